"""`seepp`: one command with a subcommand per pipeline stage and for using the results.

A thin layer: each command checks its arguments, then calls the library below. The modules
register their commands on the one app (`seepp.cli.app`) when imported here.
"""

from seepp.cli import bench, data, pipeline, robust, runs, spell, use  # noqa: F401 (they register the commands)
from seepp.cli.app import app
from seepp.core.errors import run_or_exit


def main():
    run_or_exit(app)
