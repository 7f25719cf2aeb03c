"""PettingZoo environments. Import the module of an id from :mod:`epizoo.registration`."""
