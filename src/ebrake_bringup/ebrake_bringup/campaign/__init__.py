"""Campaigns of many landings from one YAML spec, run on Dask distributed (docs/campaign.md).

``spec`` expands a spec into landings, ``parameters`` resolves a landing's dotted parameter
names onto the frozen plant and controller configs, ``registry`` looks up what the code offers
(scenario groups, policies, actuator presets), ``landing`` runs one landing into one result row,
``store`` keeps the rows content-addressed on disk, ``engine`` drives the Dask cluster and
``summary`` writes the markdown summary and the plots.
"""
