"""``hevval example [DIR]``: the emulated bench sample, its CAN log and mapping, and a README, in a
folder of the user's, so that the main job runs anywhere after ``pip install hevval``.

The files are whatever the installation ships as the sample (a wheel carries them in
``hevval/data/bench/``, a checkout reads ``datasets/bench/``; :data:`FILES`): copied byte for
byte, so ``hevval validate ctcbc_bench.mcap`` in the folder gives the verdict the project's own
tests give.  Nothing is overwritten: a folder that already holds one of the files is refused
(exit 2) before anything is written; a missing folder is created (its parent must exist).
"""

from __future__ import annotations

import os
from pathlib import Path

from hevval.core.errors import HevvalInputError

#: the sample's files, in the order they are written: the native MCAP run, the raw CAN log of the
#: same run, its DBC and the mapping that names the DBC and the signals
FILES = ("ctcbc_bench.mcap", "ctcbc_bench.log.gz", "ctcbc_bench.dbc", "ctcbc_bench.toml")
README = "README.md"
DEFAULT_DIR = "hevval-example"


def readme_text(folder: Path) -> str:
    """The README written beside the sample: what each file is and the commands to run, as written."""
    from hevval import __version__

    return f"""# hevval example: the emulated bench run over the CTCBC cycle

Written by `hevval example {folder.name}` (hevval {__version__}).  The run is the reference
15 t parallel hybrid bus over the China typical city bus cycle on hevval's emulated test bench
(no public bench log of a hybrid bus exists): a plant with its own equations and imperfections,
measured through realistic sensor chains, so the models can disagree with it.

| file | what it is |
|---|---|
| `ctcbc_bench.mcap` | the bench log in hevval's native MCAP layout (opens in Foxglove) |
| `ctcbc_bench.log.gz` | the same run as a raw CAN log (candump `-l`, gzip) |
| `ctcbc_bench.dbc` | the DBC of that CAN log |
| `ctcbc_bench.toml` | the mapping: which CAN signal is which canonical channel, in which unit |

Run, in this folder:

```sh
hevval validate ctcbc_bench.mcap                                      # the six checks, Table 3 gates
hevval validate ctcbc_bench.mcap --html report.html --junit checks.xml
hevval validate ctcbc_bench.log.gz --mapping ctcbc_bench.toml         # the same run from raw CAN
hevval inspect ctcbc_bench.mcap                                       # channels, rates, units
hevval init ctcbc_bench.log.gz --dbc ctcbc_bench.dbc -o my_mapping.toml   # scaffold a mapping
```

Exit codes: 0 every gate passed, 1 a gate failed, 2 bad input or usage, 3 a bug in hevval.
The data are hevval's own (MIT licence, like hevval); how they were made: hevval's
`datasets/README.md`, section `bench/`.
"""


def source_dir() -> Path:
    """Where this installation keeps the sample."""
    from hevval.core.resources import bench_sample_dir

    return bench_sample_dir()


def write_example(folder: str | os.PathLike = DEFAULT_DIR) -> list[Path]:
    """Copy the sample into ``folder`` and write its README; returns the files written.

    Raises :class:`HevvalInputError` (nothing written) if ``folder`` is a file, its parent does
    not exist, one of the files is already there, or the installation has no sample."""
    import shutil

    from hevval.core.atomic import atomic_path, write_text

    folder = Path(folder)
    src = source_dir()
    missing = [f for f in FILES if not (src / f).is_file()]
    if missing:
        raise HevvalInputError(src, f"this installation has no bench sample ({', '.join(missing)} missing)")
    if folder.exists() and not folder.is_dir():
        raise HevvalInputError(folder, "is a file; name a folder to write the example into")
    parent = folder.resolve().parent
    if not parent.is_dir():
        raise HevvalInputError(folder, f"folder {parent} does not exist")
    taken = [f for f in (*FILES, README) if (folder / f).exists() or (folder / f).is_symlink()]
    if taken:
        raise HevvalInputError(folder / taken[0], "already exists; hevval example never replaces a file "
                                                  "(choose another folder)")
    folder.mkdir(exist_ok=True)
    written = []
    for name in FILES:
        with atomic_path(folder / name) as tmp:
            shutil.copyfile(src / name, tmp)
        written.append(folder / name)
    write_text(folder / README, readme_text(folder))
    written.append(folder / README)
    return written
