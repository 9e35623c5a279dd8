"""The README's main job (``make demo``).

Runs the most complete pipeline that exists: the paper reproductions of
Sec. II (the E(k) table and Fig. 1) through the CLI.
"""

from __future__ import annotations

import sys

from click.testing import CliRunner


def main(argv: list[str] | None = None) -> int:
    from aerial_ldp.cli.main import cli

    status = 0
    for args in (["paper", "trials"], ["paper", "fig1"]):
        print(f"$ aerial-ldp {' '.join(args)}", flush=True)
        result = CliRunner().invoke(cli, args, catch_exceptions=False)
        print(result.output)
        status |= result.exit_code
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
