"""Scene specs and scenario tables: data plus the loaders that validate it."""
