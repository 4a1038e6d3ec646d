"""``python -m woundflow``: the command line (same as the ``woundflow`` script)."""

from woundflow.cli import main

if __name__ == "__main__":
    main()
