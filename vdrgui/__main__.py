import sys

from .app import main

if __name__ == "__main__":  # not when a worker process re-imports this module
    sys.exit(main())
