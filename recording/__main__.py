"""`python -m recording record|replay|teach|teleop ...`: the same commands as `intentreact`,
without importing every area (what tests and robots without the full install run)."""

from __future__ import annotations

import typer

from recording import cli

app = typer.Typer(no_args_is_help=True, add_completion=False)
app.add_typer(cli.record_app, name="record")
app.add_typer(cli.teach_app, name="teach")
app.command("replay")(cli.replay)
app.command("teleop")(cli.teleop)

if __name__ == "__main__":
    app()
