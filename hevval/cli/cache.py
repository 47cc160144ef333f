"""``hevval cache info|clear``: what hevval keeps in its cache, and emptying it (:mod:`hevval.sim.cache`)."""

from __future__ import annotations

import typer

from hevval.cli._common import guarded


def register(app: typer.Typer) -> None:
    sub = typer.Typer(help="Show or empty hevval's cache (vehicle setups, compiled simulator).",
                      no_args_is_help=True)

    @sub.command("info")
    @guarded
    def info_cmd(json_out: bool = typer.Option(False, "--json", help="Print the figures as JSON.")) -> None:
        """Cache root, entries and sizes, the current compiled-code tag, numba's cache directories."""
        import json

        from hevval.sim import cache
        d = cache.info()
        if json_out:
            typer.echo(json.dumps(d, indent=2))
            return
        typer.echo(f"cache root     {d['root']}")
        typer.echo(f"compiled tag   {d['compiled_tag']}")
        typer.echo(f"vehicle setups {d['setups']['count']} ({d['setups']['bytes'] / 1e6:.2f} MB)")
        typer.echo(f"ahead-of-time  {len(d['aot']['builds'])} build(s) ({d['aot']['bytes'] / 1e6:.2f} MB), "
                   f"current one {'present' if d['aot']['current'] else 'absent'}")
        for j in d["jit"]:
            typer.echo(f"numba JIT      {j['dir']}: {j['files']} file(s) ({j['bytes'] / 1e6:.2f} MB)")

    @sub.command("clear")
    @guarded
    def clear_cmd() -> None:
        """Remove every cached vehicle setup, ahead-of-time build and hevval's numba JIT files."""
        from hevval.sim import cache
        n = cache.clear()
        typer.echo(f"removed {n['setups']} setup(s), {n['aot_builds']} ahead-of-time build(s), "
                   f"{n['jit_files']} JIT file(s) from {cache.cache_dir()}")

    app.add_typer(sub, name="cache")
