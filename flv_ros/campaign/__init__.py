"""Monte Carlo campaigns on Dask (tools layer): the campaign file, the results store,
the cluster and the progress display.  The numerics (draws, scoring, statistics) are in
:mod:`flv_ros.core.montecarlo` and :mod:`flv_ros.core.mc_stats`, which import no Dask."""
