"""metrics: image metrics, noise-aware comparison, tables and plots (DESIGN.md "Metrics").

::

    import metrics
    scores = metrics.compare(img, ref, mask, ref_variance)     # {"rmse": ..., "relmse": ..., "flip": ..., ...}
    metrics.write_images(out / "images", "ref", ref, scores["p99"])
    metrics.write_error_maps(out / "images", stem, img, ref, mask)
    metrics.write_csv(rows, out / "results.csv", metrics.RESULT_COLUMNS)
    (out / "results.md").write_text(metrics.markdown_table(rows, metrics.RESULT_COLUMNS))
    metrics.plot_time_vs_error(rows, out / "pareto_teapot_sky.png", "teapot_sky")

Definitions (all over the foreground pixels of all cameras together and all three channels) are in
:mod:`metrics.scores`; the tonemap and p99 in :mod:`metrics.display`; error-map scales in
:mod:`metrics.error_maps`; cell formats in :mod:`metrics.tables`; the Pareto front in :mod:`metrics.plots`.
"""

from .display import REC709, luminance, reference_p99, tonemap
from .error_maps import ERROR_MAP_SCALES, apply_colormap, error_map, write_error_maps, write_images
from .plots import AXIS_LABELS, curve_names, knob_order, pareto_front, plot_time_vs_error, scene_point_rows
from .scores import KNOWN_METRICS, RELMSE_EPS, TABLE_METRICS, compare, relmse, flip_exposures, flip_map, ssim_map
from .tables import RESULT_COLUMNS, format_cell, markdown_table, write_csv

__all__ = ["compare", "relmse", "KNOWN_METRICS", "TABLE_METRICS", "RELMSE_EPS", "flip_map", "flip_exposures", "ssim_map",
           "tonemap", "reference_p99", "luminance", "REC709",
           "error_map", "apply_colormap", "write_error_maps", "write_images", "ERROR_MAP_SCALES",
           "write_csv", "markdown_table", "format_cell", "RESULT_COLUMNS",
           "pareto_front", "plot_time_vs_error", "knob_order", "curve_names", "scene_point_rows", "AXIS_LABELS"]
