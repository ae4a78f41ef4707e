import pyarrow as pa
import pytest

from backend.batch.executor import Executor, ExecutorConfig
from backend.batch.store import read_table
from backend.batch.sweep import run_sweep

from .support import tiny


@pytest.fixture(scope="session")
def inproc_tiny(tmp_path_factory: pytest.TempPathFactory) -> pa.Table:
    """The tiny sweep run once in-process: its table (the reference of the Ray runs)."""
    out = tmp_path_factory.mktemp("inproc")
    with Executor(ExecutorConfig(workers=1)) as ex:
        run_sweep(tiny(2), out, ex, progress=False)
    return read_table(out)
