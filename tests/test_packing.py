"""Packed parameters: tables laid out by ``pack`` come back by ``table``, in Python and compiled,
and ``matrix`` is a view (shared memory, the read-only flag kept) that refuses more cells than
its array holds."""

import numba
import numpy as np
import pytest

from exosmc.packing import matrix, pack, table, unpack


@numba.njit
def _tables(params):
    first, second, third = table(params, 0), table(params, 1), table(params, 2)
    return first.copy(), second.copy(), third[0, 0], first.strides


@numba.njit
def _write_through(flat, rows, cols, value):
    view = matrix(flat, rows, cols)
    view[rows - 1, cols - 1] = value
    return view.shape


def test_tables_come_back_as_packed_in_python_and_compiled():
    a, b = np.arange(6.0).reshape(2, 3), np.array([1.5, -2.0])
    params = pack(a, b, 3.25)
    first, second, third, strides = _tables(params)
    np.testing.assert_array_equal(first, a)
    np.testing.assert_array_equal(second, b[None, :])
    assert third == 3.25 and strides == (24, 8)
    for got, want in zip(unpack(params), (a, b[None, :], [[3.25]])):
        np.testing.assert_array_equal(got, want)


def test_matrix_is_a_view_of_its_array_compiled_and_in_python():
    flat = np.zeros(7)
    assert _write_through(flat, 2, 3, 9.0) == (2, 3)
    assert flat[5] == 9.0 and flat.sum() == 9.0  # row-major: cell (1, 2) is the sixth float
    view = matrix(flat, 3, 2)
    view[0, 1] = 4.0
    assert flat[1] == 4.0


def test_a_read_only_table_stays_read_only_compiled():
    params = pack(np.ones((2, 2)))

    @numba.njit
    def write(params):
        table(params, 0)[0, 0] = 2.0

    with pytest.raises(numba.core.errors.TypingError, match="read-only|readonly|immutable"):
        write(params)


@pytest.mark.parametrize("rows, cols", [(2, 4), (8, 1), (-1, 2)])
def test_matrix_refuses_more_cells_than_the_array_holds(rows, cols):
    with pytest.raises(ValueError):
        _write_through(np.zeros(7), rows, cols, 1.0)
