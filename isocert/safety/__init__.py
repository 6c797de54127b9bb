"""The mathematics of the safety filter: safe set S, its ellipse covering, the ZCBF rows, the
QP and the filter step (reference NumPy path and the compiled hot path). Pure: no simulation,
no report, no file IO."""
