from .cli import main
from .master import exit_without_teardown

exit_without_teardown(main())
