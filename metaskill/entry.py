"""The `metaskill` console script: `plan` with plain arguments runs without the CLI framework."""

from __future__ import annotations

import sys


def main() -> None:
    """Console-script entry point."""
    if len(sys.argv) > 1 and sys.argv[1] == "plan":
        from metaskill.plan_command import fast_main

        code = fast_main(sys.argv[2:])
        if code is not None:
            sys.exit(code)
    from metaskill.cli import main as cli_main

    cli_main()


if __name__ == "__main__":
    main()
