"""Plant models from physical parameters: continuum hub-beam, quasimodal LTV matrices, MuJoCo chain."""
