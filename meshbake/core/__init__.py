"""core: what every other package stands on, and nothing of meshes.

Errors (exit codes 2 and 1), argument checks, paths and refusing to overwrite inputs, atomic
writes, available memory, thread counts, SIGTERM handling, the version. Imports only the standard
library and numpy; no other meshbake package.
"""
