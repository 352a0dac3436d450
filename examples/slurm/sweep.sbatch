#!/bin/bash
# A sweep over the nodes of a Slurm cluster: one MPI rank per core, rank 0 hands out the DEM
# mills (the largest first) and the model runs, and writes OUT. Submit from a clone:
#   sbatch examples/slurm/sweep.sbatch examples/sweep-speed-filling.toml
# comminute must be built on the cluster against its MPI (see the README, "Sweeps over MPI"):
#   module load openmpi && cargo build --release --features mpi
#SBATCH --job-name=comminute-sweep
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=16
#SBATCH --cpus-per-task=1
#SBATCH --time=02:00:00
#SBATCH --output=comminute-sweep-%j.log
set -euo pipefail

config=${1:?usage: sbatch sweep.sbatch CONFIG.toml}
bin=${COMMINUTE:-$SLURM_SUBMIT_DIR/target/release/comminute}
# Output and DEM cache on a file system that every node sees (not node-local /tmp): the ranks
# write the DEM records there and the models read them back. A rerun after a failure or a
# time-out finds the finished mills there and runs only the rest.
out=$SLURM_SUBMIT_DIR/sweep-$SLURM_JOB_ID
cache=$SLURM_SUBMIT_DIR/dem-cache

module load openmpi 2>/dev/null || true
# Each rank is bound to its --cpus-per-task cores and runs that many threads; raise both
# together for large mills (thousands of balls), keep 1 for many small ones.
srun --cpu-bind=cores "$bin" sweep "$config" --out "$out" --cache "$cache" \
    --threads-per-rank "$SLURM_CPUS_PER_TASK"
# Without Slurm's PMI support in OpenMPI, launch with mpirun inside the allocation instead:
#   mpirun --map-by "slot:PE=$SLURM_CPUS_PER_TASK" "$bin" sweep "$config" --out "$out" \
#       --cache "$cache" --threads-per-rank "$SLURM_CPUS_PER_TASK"
