"""A work schedule for persistent CPU workers: many steps in one launch, every core busy.

One kernel launch runs up to :data:`MAX_STEPS` steps. Its work is a sequence of *phases* (a
stage of the table build, one colour of the pair pass, the particles' step), each split into
*units* that do not depend on one another; a phase starts only when every unit of the phase
before it is done. The kernel's parallel loop starts one *worker* per thread, and each worker
runs the same loop:

1. wait until the record of the next phase is published;
2. claim units with an atomic ticket counter and run them, until none is left;
3. the worker that completes a phase's last unit decides the next phase from the state (a
   table build due, a fault, the last step: a function of the state, so a decision the other
   workers would all make alike) and publishes its record.

A worker only ever waits for the next record, which is published as soon as the units of the
current phase are done; every one of those units was claimed by a worker that is running it,
so the schedule cannot deadlock, whatever the thread pool does: a single worker runs every
phase in order. Which worker runs a unit does not change its result (units of a phase write
disjoint data, in a fixed order within each, and the units follow from the state alone), so
a run is bit-identical for any number of threads.

The records live in the scratch array ``sched`` (int32): ``sched[DONE]`` the steps completed
in this launch, then one record of :data:`STRIDE` ints (a cache line) per phase: the tag
(``epoch << 8 | kind``, published last), the number of units, the step offset, the claim and
the done counters. The tag carries the launch's epoch, so records of earlier launches need no
clearing; claims and done counters are cleared by the publisher before it publishes.
"""

import taichi as ti

#: steps one launch may run (the record array holds MAX_STEPS x PHASES_PER_STEP records)
MAX_STEPS = 1024
#: phases a step may take: 7 table-build stages, the table's reach, 2 colours of index
#: blocks or up to 4 colours of tiles, the particles' step (engine.py)
PHASES_PER_STEP = 13
STRIDE = 16  # ints per record: one 64-byte cache line, so records do not share lines
DONE = 0
HEADER = STRIDE
TAG, UNITS, STEP, CLAIM, FINISHED = 0, 1, 2, 3, 4
#: epochs are taken modulo this (the tag keeps the epoch in its upper 23 bits)
EPOCHS = 1 << 22


def size() -> int:
    """Elements of the ``sched`` array."""
    return HEADER + STRIDE * (MAX_STEPS * PHASES_PER_STEP + 2)


@ti.func
def read(d: ti.template(), k):
    """An atomic read of sched[k] (a read-modify-write: never hoisted out of a wait loop,
    and ordered after every store made before the write it observes)."""
    return ti.atomic_add(d.sched[k], 0)


@ti.func
def publish(d: ti.template(), p, kind, units, s, epoch):
    """Publish record p: kind with units units at step offset s of launch epoch."""
    base = HEADER + p * STRIDE
    d.sched[base + UNITS] = units
    d.sched[base + STEP] = s
    d.sched[base + CLAIM] = 0
    d.sched[base + FINISHED] = 0
    tag = epoch * 256 + kind
    ti.atomic_add(d.sched[base + TAG], tag - d.sched[base + TAG])  # last: the release


@ti.func
def run(d: ti.template(), epoch, unit: ti.template(), after: ti.template(), stop: ti.template()):
    """One worker's loop over the published phases of a launch (see the module docstring):
    ``unit(d, kind, u, units, s)`` runs unit u of a phase, ``after(d, p, kind, s)`` decides
    and publishes record p, the phase after kind at step offset s; a phase of kind stop
    ends the launch."""
    p = 0
    going = True
    while going:
        base = HEADER + p * STRIDE
        tag = read(d, base + TAG)
        while tag // 256 != epoch:
            tag = read(d, base + TAG)
        kind = tag % 256
        if kind == stop:
            going = False
        else:
            units = read(d, base + UNITS)
            s = read(d, base + STEP)
            claiming = True
            while claiming:
                u = ti.atomic_add(d.sched[base + CLAIM], 1)
                if u >= units:
                    claiming = False
                else:
                    unit(d, kind, u, units, s)
                    if ti.atomic_add(d.sched[base + FINISHED], 1) == units - 1:
                        after(d, p + 1, kind, s)
            p += 1


@ti.func
def share(u, units, count):
    """[lo, hi): the items 0..count-1 of unit u of units (contiguous, balanced)."""
    lo = ti.cast(ti.cast(u, ti.i64) * count // units, ti.i32)
    hi = ti.cast(ti.cast(u + 1, ti.i64) * count // units, ti.i32)
    return lo, hi
