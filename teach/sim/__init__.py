"""The project's own generator of synthetic takes with ground truth.

``scene`` lays out a table and cubes and draws a task (the ten tasks of the paper's
Table I, or random ones); ``operator`` plays a scripted operator who performs it (true
tool-tip path, trigger, true cube tracks); ``sensors`` turns the truth into what the
sensors would report (IMU hand estimate, camera object observations); ``takes`` writes a
take folder with ``truth.json``; ``score`` compares a correction with the truth.
"""
