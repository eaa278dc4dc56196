"""Commissioning a drive: find the nodes on a bus (:mod:`.scan`), check one against its
description without enabling it (:mod:`.check`)."""
