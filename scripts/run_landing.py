"""``ros2 run ebrake_bringup run_landing`` from a checkout (after ``. scripts/bootstrap.sh``)."""

import sys

from ebrake_bringup.commands.run_landing import main

if __name__ == "__main__":
    sys.exit(main())
