"""Reports from the result files: the paper-shaped tables (:mod:`crossdex.reports.tables`), the scripted-grasp table
(:mod:`crossdex.reports.scripted_table`) and the page of ``make tables`` (:mod:`crossdex.reports.page`)."""
