"""graindrag beside LAMMPS: ``bridge`` writes a simulation's state as a LAMMPS data file
and the same step as a LAMMPS input deck, runs LAMMPS (MPI or in process) and reads its
files back; ``backend`` runs whole experiments (scenarios) in LAMMPS and reads their
results back as graindrag's.  LAMMPS itself is optional (``graindrag.extras``)."""
