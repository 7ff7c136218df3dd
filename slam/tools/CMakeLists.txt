# CLI tools of the engine.
