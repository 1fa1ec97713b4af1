"""The configuration: each scenario setting declared once (:mod:`.spec`, :mod:`.tables`, :mod:`.spraying`), the
scenario that holds them (:mod:`.settings`), its validation (:mod:`.validate`), loading and merging
(:mod:`.scenario`), the built-in catalogue (:mod:`.catalog`), the reference docs (:mod:`.schema`) and a run's
identity (:mod:`.identity`). Imports nothing of cosim's but its errors."""
