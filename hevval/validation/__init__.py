"""The validation application: Table 2 checks, the pipeline over a run, initial states, results and
comparisons of runs (the paper's Table 3 and Table 5)."""
