"""The built-in control laws, one module each. Every module here is imported by
:mod:`exosmc.control.registry` and registers its controller class: adding a controller is adding
one file to this folder."""
