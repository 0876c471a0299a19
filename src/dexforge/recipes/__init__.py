"""The source papers' pipelines composed from the packages (``gendexhand``: policy generation)."""
