"""Private machinery shared by the model packages (not public API).

- `_params`: `param(...)` field declarations (unit, domain, typical range) and the
  `Params` base class (`check()`, repr, `summary()`), `UnitWarning`;
- `_validate`: input checks that raise `ValueError` eagerly and guard traced values
  with `eqx.error_if`;
- `_batching`: the batching convention (`batch_shape`, `map_over_batch`, `require`);
- `_errors`: `SolverError`, result codes;
- `_x64`: switches JAX to float64 before any model module makes an array.
"""
