import sys

from pipelines.bench_ld.grid import main

sys.exit(main())
