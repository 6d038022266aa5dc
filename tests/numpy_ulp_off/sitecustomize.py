"""On PYTHONPATH (with tests/), every Python process starts with numpy's dispatched transcendental ufuncs one ulp
off (tests/machine_bits.py); the kernels must be compiled already, since numba cannot type the replacements."""

import machine_bits

machine_bits.numpy_one_ulp_off().__enter__()
