"""sedlab job service: runs engine scenes under mpirun and hands back their files."""
