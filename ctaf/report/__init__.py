"""What a person looks at: the mission replay page, experiment reports, shared figures.

Modules here read logs, results and scenarios; nothing here loads the physics engine.
"""
