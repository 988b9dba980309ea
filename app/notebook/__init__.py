"""mm-lab in Jupyter: the notebook API (`Lab`) and the launcher entry behind Jupyter's proxy.

Owns: `lab` (Lab, Run, LiveView, Grade), `kernel` (what a Lab keeps in the kernel), `cell` (a cell's
controller as a controller file), `proxy` (URLs under Jupyter's proxy, jupyter-server-proxy's entry
point). May import everything below it (`sim`, `grading`, `ui` for the live app); nothing imports
it. Importing it imports no Jupyter package: IPython is used when a kernel has loaded it,
jupyter-server-proxy reads `proxy`.
"""

from app.notebook.lab import Grade, Lab, LiveView, Picture, Run

__all__ = ["Grade", "Lab", "LiveView", "Picture", "Run"]
