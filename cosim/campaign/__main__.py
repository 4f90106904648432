"""Runs a campaign file on Dask and writes out/campaigns/<file stem>/ (results.csv, index.html).

`make campaign CAMPAIGN=<file.toml> [WORKERS=n] [SCHEDULER=tcp://host:8786]`, that is
`python -m cosim.campaign <file.toml> [--workers n] [--scheduler tcp://host:8786]` from the
repository root."""

import argparse
import sys

from ..paths import FMU_PATH
from . import CampaignError, run_campaign


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m cosim.campaign", description=__doc__.splitlines()[0])
    ap.add_argument("campaign", help="the campaign file (TOML), e.g. campaigns/vehicles_mu_sc.toml")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: the CPUs)")
    ap.add_argument("--scheduler", default=None, help="an existing Dask scheduler (tcp://host:8786); its workers run")
    ap.add_argument("--fmu", default=str(FMU_PATH), help="the FMU (default: $EVPROPULSION_FMU or target/fmu/...)")
    ap.add_argument("--out", default=None, help="output folder (default: out/campaigns/<file stem>)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    args = ap.parse_args(argv)
    try:
        run_campaign(args.campaign, args.fmu, args.workers, args.scheduler, args.out, progress=not args.no_progress)
    except (CampaignError, OSError) as e:
        sys.exit(f"campaign: {e}")


if __name__ == "__main__":
    main()
