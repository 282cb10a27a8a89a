"""``python -m tacit``: the console script."""

from tacit.cli import console

if __name__ == "__main__":
    console()
