"""keybake's command line, built from registries.

* commands: one module each (:mod:`.resample`, :mod:`.convert`, :mod:`.inspect`,
  :mod:`.diff`, :mod:`.schema`), registered with one line in :mod:`.main`
  (:mod:`.registry`);
* options: declared once in :mod:`.options`, defaults from the library's
  ``*_DEFAULTS``; format choices and each format's reader/writer flags come
  from :data:`keybake.formats.FORMATS` at parse time;
* errors and warnings: :mod:`.session` prints them, mapping library parameter
  names to flags in one place (:mod:`.flags`).
"""
