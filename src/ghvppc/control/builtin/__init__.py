"""The built-in controllers, one module each, registered in :mod:`ghvppc.control.registry`.

Each module is what a third-party controller file is (``docs/extending.md``): its
compiled ``reset``/``step`` kernels, its validated parameters, its state size, its
display name and plot style, in one class.  The registry lists them as
``module:Name`` references and loads them with the same code as a user's
``-c file.py:Name``.

* :mod:`.nppc`, :mod:`.ppc`, :mod:`.dsmc` -- the dual-loop ISMC kernel
  (:mod:`ghvppc.control.ismc`) in its three modes;
* :mod:`.pid` -- the cascaded PID (:mod:`ghvppc.control.pid`);
* :mod:`.fixed` -- the fixed-gain law ``u = u0 + G z`` (``lqr``, plant-only runs).
"""
