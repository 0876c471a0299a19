"""Scale-out over tasks: one job per task, run by an executor (a local process pool or Ray).

``jobs``      what a job is (an instruction or a task directory), ids, inputs, per-job status files
``executors`` the executor registry: ``local`` (process pool sized to the cores) and ``ray``
``runner``    the function a worker runs for one job (``dexforge run`` / train-eval-collect)
``batch``     the driver: submission, per-job retries, resume, the batch summary and report
"""

from dexforge.scale.batch import BatchOptions, BatchResult, run_batch
from dexforge.scale.executors import EXECUTORS
from dexforge.scale.jobs import JobSpec, jobs_from_input

__all__ = ["EXECUTORS", "BatchOptions", "BatchResult", "JobSpec", "jobs_from_input", "run_batch"]
