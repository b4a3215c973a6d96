"""``python -m commonupproad ...``: the same command line as ``commonupproad ...``."""
from commonupproad.cli import main

if __name__ == "__main__":
    main()
