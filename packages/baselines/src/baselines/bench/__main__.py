import sys

from baselines.bench.cli import main

sys.exit(main())
