"""``ros2 run ebrake_bringup echo`` from a checkout (after ``. scripts/bootstrap.sh``)."""

import sys

from ebrake_bringup.commands.echo import main

if __name__ == "__main__":
    sys.exit(main())
