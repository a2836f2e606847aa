"""Engine benchmark (graindrag against LAMMPS with 1 and 2 ranks); see graindrag.benchmark."""

from graindrag.benchmark import main

if __name__ == "__main__":
    main()
