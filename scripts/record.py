"""``ros2 run ebrake_bringup record`` from a checkout (after ``. scripts/bootstrap.sh``)."""

import sys

from ebrake_bringup.commands.record import main

if __name__ == "__main__":
    sys.exit(main())
