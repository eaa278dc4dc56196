"""What every part of the bench stands on, the emulated drive and the controller alike: the one
exception root (:mod:`kernel.errors`), the one way to check a parameter (:mod:`kernel.params`)
and the strict TOML tables read through it (:mod:`kernel.tables`). It imports nothing else of
the bench."""
