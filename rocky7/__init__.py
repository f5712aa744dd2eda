"""rocky7: mission language, MarsYard simulator and batch harness for the Rocky 7 rover prototype."""

from rocky7.cache_files import use_numba_cache_dir

use_numba_cache_dir()  # numba's cache in rocky7's cache root, before anything imports numba
