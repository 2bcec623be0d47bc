"""A 3-D view of a hand and of its grasp trials, as one self-contained HTML page.

``film_and_track`` runs a trial once for both its film (``codesign.sim.film_grasp``'s)
and its view; ``write_view`` writes the page. ``python -m codesign.view`` makes one from
a design source (docs/usage.md, "A 3-D view").
"""

from codesign.view.page import page_data, render_page, write_view
from codesign.view.trial import ViewTrial, film_and_track

__all__ = ["ViewTrial", "film_and_track", "page_data", "render_page", "write_view"]
