"""``python -m eval`` is ``epizoo-bench``."""

from eval.cli import main

if __name__ == "__main__":
    main()
