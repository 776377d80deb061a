"""Colours and sizes shared by the static figures (:mod:`wmlabel.viz.plot`, :mod:`wmlabel.viz.snapshots`)."""

# Paper-figure colours: active blue, weightless red; faint versions outside the interval.
C_ACTIVE = "#2a6edc"
C_WEIGHTLESS = "#dc2d28"
C_ACTIVE_FAINT = "#cfdcf3"
C_WEIGHTLESS_FAINT = "#f4d2d0"
C_SUPPORT = "#2aa150"
C_CONTACT = "#f08c14"
C_NONE = "#f4f4f4"
C_INTERVAL = "#dc2d28"
ZOOM_3D = 1.45  # snapshot panels: enlarge the 3D box within its axes
