#!/bin/bash
# Merges every part file of the shared directory into the outputs of an unsharded run (submit
# it with --dependency=afterok:<array job id>). Environment: ISAC_PARTS (/shared/isac/parts),
# ISAC_OUT (/shared/isac/merged).
#SBATCH --job-name=isac-merge
#SBATCH --output=isac-merge-%j.out
set -euo pipefail
parts=${ISAC_PARTS:-/shared/isac/parts}
isac merge "$parts"/*.part-*-of-* --out "${ISAC_OUT:-/shared/isac/merged}"
