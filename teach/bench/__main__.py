"""Run the benchmark sections (``make bench``)."""

from __future__ import annotations

import argparse
import importlib
import time

from rich.console import Console

from teach.bench import SECTIONS


def main() -> None:
    """Run every section, or the ones named on the command line."""
    parser = argparse.ArgumentParser(prog="python -m teach.bench")
    parser.add_argument("sections", nargs="*", choices=[[], *SECTIONS], default=[])
    parser.add_argument("--quick", action="store_true", help="smaller runs, for a smoke check")
    args = parser.parse_args()
    console = Console()
    for name in args.sections or list(SECTIONS):
        module = importlib.import_module(SECTIONS[name])
        console.rule(f"[bold]{module.TITLE}")
        start = time.perf_counter()
        module.run(args.quick)
        console.print(f"[dim]{name}: {time.perf_counter() - start:.1f} s[/dim]\n")


if __name__ == "__main__":
    main()
