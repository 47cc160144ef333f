"""Energy-management study (issue 13): the dynamic-programming optimum on a quasi-static
backward model (:mod:`hevval.ems.backward`, :mod:`hevval.ems.dp`) and the comparison of
DP, T-ECMS (29), WL-ECMS (30) and a rule baseline in the closed loop
(:mod:`hevval.ems.study`)."""
