"""The `det` command (uam_det.cli): the one layer above the engine (det), the reports (reports),
the vehicles and the fault catalog, so that each of those imports only the layers below it
(reports reads det's run folders; det never imports reports)."""
