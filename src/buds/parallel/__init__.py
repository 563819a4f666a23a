"""One job engine for independent jobs (collection episodes, evaluation trials, trainings): in this process, in a
pool of spawned processes, or as Ray tasks on a cluster, with the results in job order."""

from buds.parallel.engine import WorkerDiedError, imap_jobs, run_jobs
from buds.parallel.state import clear_process_state, process_state

__all__ = ["WorkerDiedError", "clear_process_state", "imap_jobs", "process_state", "run_jobs"]
