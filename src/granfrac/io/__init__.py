"""The HDF5 files of DESIGN §5: the only package that imports h5py."""
