"""Simulated rig: one seeded world shared by the simulated camera and the simulated coils.

Modules (one job each): :mod:`.disks` elastic disk dynamics, :mod:`.flow` flow fields,
:mod:`.phantoms` vessel phantoms (wall masks), :mod:`.robot` rolling microrobot,
:mod:`.world` the shared world, :mod:`.scenes` scenario builders, :mod:`.render` bright-field
renderer, :mod:`.camera` ``SimCamera``, :mod:`.coils` ``SimCoils`` and :mod:`.pump`
``SimPump`` (the channel's flow through its cross-section).
"""
