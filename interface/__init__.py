"""What plant, controller, FMUs and master share: the signal interface and the parameter files.

Pure Python: importing it never pulls in Exudyn, fmpy or any part of the project.
"""
