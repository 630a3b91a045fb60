"""The step's control words: the int32 ``flags`` and real ``fvals`` arrays of a State.

Kernels and the host talk through these two small arrays (part of the State, so checkpoints
and the guard's snapshot carry them): table overflow and its size, the blow-up guard's record,
the rebuild request and count, the field cache of a prepare stage, the parallel step's status,
and what is left of the skin allowance. Each index is named here once; every module that reads
or writes a flag imports it from here.
"""

import taichi as ti

# flags (int32)
F_OVERFLOW = 0  # 1 pair table, 2 wall table
F_OVERFLOW_PARTICLE = 1
F_OVERFLOW_COUNT = 2
F_BLOWUP = 3  # 1 non-finite or too fast, 2 went through a wall
F_BLOWUP_PARTICLE = 4
F_BLOWUP_STEP = 5  # step offset within the launch
F_BLOWUP_WALL = 6
F_REBUILD = 7  # 1: rebuild (carry from the current lists), 2: refill from layer [1]
F_REBUILDS = 8  # rebuilds since the host last read the flags
F_BLOWUP_COUNT = 9  # guard firings in this launch (the first one records)
F_FIELD_STALE = 10  # 1: the cached prepare-stage fields are stale (set_state): evaluate now
F_FIELD_GO = 11  # 1: the prepare stage evaluates in this step (refresh_every), 0: keeps cache
F_STEP_STATUS = 12  # the parallel step's outcome: 1 done, 3 done and a rebuild due, 0 a fault
N_FLAGS = 13

# fvals (real): fvals[0:6] hold the guard's blow-up values (x, y, vx, vy, omega, step length)
#: fvals[V_SKIN_LEFT]: metres any particle may still travel before the skin checks are needed
#: (fused layout; 0: check every step)
V_SKIN_LEFT = 7

OVERFLOW_KINDS = {1: "pair", 2: "wall"}


@ti.func
def running(d: ti.template()):
    """Whether no fault flag is raised (a table overflow or the blow-up guard): a step may
    go on."""
    return d.flags[F_OVERFLOW] == 0 and d.flags[F_BLOWUP] == 0
