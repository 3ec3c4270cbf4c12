"""Plotting and animation helpers.

Every function returns a matplotlib figure, animation or ipywidgets widget and
never calls ``plt.show()``; notebooks and ``lego-slam figures`` display or save
what they get.  matplotlib is imported inside the functions.
"""
