"""``python -m tacit``: the console script."""

from tacit.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
